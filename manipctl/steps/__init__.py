"""Step types: one module each (its model, and its handler); `registry.STEPS` is the one list of them."""
