"""Settings shared by the kernel tests."""

#: The integrator alone, at exactly the lengths a test gives: one sampled window after a fixed
#: transient (no adaptive transient, no convergence windows), as the scipy references run.
KERNEL_ONLY = {"converge": False, "adaptive_transient": False}
