"""The simulated world: MuJoCo scene composition (`scene`) and the stateful simulator session (`session`)."""
