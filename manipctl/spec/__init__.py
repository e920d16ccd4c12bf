"""The file formats: strict YAML loading, positions, diagnostics, the pydantic models (tasks, worlds, robots,
sweeps, step models), robot descriptions (robot.yaml + URDF + SRDF), the files a project ships and the checks of
`manipctl validate`."""
