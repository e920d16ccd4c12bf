"""Planning: collision world, joint-space (OMPL) and Cartesian planners, time parameterization."""
