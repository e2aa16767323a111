"""Software-in-the-loop: generated C built through cffi (``sil.build``) and run against the model."""
