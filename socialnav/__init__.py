"""socialnav: the application (command line, demo, pipelines)."""
