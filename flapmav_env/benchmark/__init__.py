"""The throughput benchmark (``flapmav bench-throughput``): the measurement
(:mod:`.throughput`) and the NumPy model it is compared with (:mod:`.numpy_ref`)."""
