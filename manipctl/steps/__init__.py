"""Step handlers: one module per step type with its `run(step, ctx, label)`; `registry.HANDLERS` maps each
step type to it. The step models are in `manipctl.spec.steps`."""
