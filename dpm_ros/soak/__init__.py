"""An hour under load (issue [M]): the soak of the closed loop (``dpm-ros bench soak``) and the
recorder throughput benchmark (``dpm-ros bench recorder``), with their process sampler, message
witness and bag accounting."""
