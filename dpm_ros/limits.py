"""The stated bounds on what the readers accept from user files (bags, model files), in one place.

Hostile or damaged files declare sizes they do not hold; every reader checks what a file declares
against these before allocating or looping.  They are generous: every bag and model the project
writes is far inside them (``msg_docs/bags.md`` and the README's model-file paragraph state them).
Bags are bounded per chunk and by compression ratio, never by total size, so a long campaign of
any length still reads.
"""

from __future__ import annotations

# ---- bags -------------------------------------------------------------------------------------------
#: Largest uncompressed size one MCAP chunk may declare (the writers' default chunk is 1 MiB;
#: :class:`~dpm_ros.bag.BagWriter` refuses a larger ``chunk_size``).
MAX_CHUNK_UNCOMPRESSED = 512 * 1024 * 1024
#: A compressed chunk may declare at most this many times its compressed size (zstd/lz4 on CDR
#: sensor data stays below 20:1) ...
MAX_COMPRESSION_RATIO = 1024
#: ... or this much, whichever is larger (small chunks of constant bytes compress very well).
RATIO_FLOOR_BYTES = 64 * 1024
#: Records without content (length 0) tolerated in one chunk or file before the data counts as
#: garbage (a zero-filled tail after a power cut is a flood of them).
MAX_EMPTY_RECORDS = 1024
#: Largest ``metadata.yaml`` (a bag of a thousand splits has one of about 1 MiB).
MAX_METADATA_BYTES = 16 * 1024 * 1024

# ---- model files ------------------------------------------------------------------------------------
#: Largest model file (the shipped ones are about 50 kB).
MAX_MODEL_FILE_BYTES = 256 * 1024 * 1024
#: History length H (the paper and the shipped models: 4).
MAX_HISTORY = 256
#: Width of one hidden layer (shipped: 64).
MAX_HIDDEN_WIDTH = 4096
#: Number of hidden layers (shipped: 3).
MAX_HIDDEN_LAYERS = 16
#: Euler sub-steps of the DPM's bicycle layer (shipped: 4).
MAX_SUBSTEPS = 50
