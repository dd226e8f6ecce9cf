"""The external simulator's reset is re-sent when its answer is lost (Fast DDS reply-channel race)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from dpm_ros.experiments.collect import CollectError
from dpm_ros.experiments.collect_external import _reset


class FakeFuture:
    def __init__(self, answered: bool, success: bool = True):
        self.answered, self.success = answered, success

    def done(self) -> bool:
        return self.answered

    def result(self):
        return SimpleNamespace(success=self.success, message="refused" if not self.success else "")


class FakeClient:
    def __init__(self, answers):
        self.answers, self.calls, self.dropped = list(answers), 0, 0

    def wait_for_service(self, timeout_sec):
        return True

    def call_async(self, request):
        self.calls += 1
        return self.answers.pop(0) if self.answers else FakeFuture(False)

    def remove_pending_request(self, fut):
        self.dropped += 1


class FakeProbe:
    def __init__(self, client):
        self.client, self.destroyed = client, False

    def create_client(self, srv, name):
        return self.client

    def destroy_client(self, client):
        self.destroyed = True

    def spin_until(self, predicate, timeout):
        return predicate()


def test_a_lost_answer_is_asked_again():
    client = FakeClient([FakeFuture(False), FakeFuture(False), FakeFuture(True)])
    probe = FakeProbe(client)
    _reset(probe, "/sim/reset", timeout=5.0, attempt=0.01)
    assert (client.calls, client.dropped, probe.destroyed) == (3, 2, True)


def test_no_answer_until_the_timeout_and_a_refusal_are_errors():
    probe = FakeProbe(FakeClient([]))
    with pytest.raises(CollectError, match="no answer"):
        _reset(probe, "/sim/reset", timeout=0.05, attempt=0.01)
    assert probe.destroyed
    with pytest.raises(CollectError, match="refused"):
        _reset(FakeProbe(FakeClient([FakeFuture(True, success=False)])), "/sim/reset", timeout=1.0)
