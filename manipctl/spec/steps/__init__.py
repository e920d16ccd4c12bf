"""Step models: one module per step type (its pydantic model, the constants the model needs), and the
registry of step types (`registry.STEPS`: name, model, what kind of step it is). Their handlers live in
`manipctl.steps`."""
