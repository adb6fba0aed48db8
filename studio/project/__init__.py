"""Projects: the project file format and building an application from it."""
