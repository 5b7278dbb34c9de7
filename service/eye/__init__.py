"""The digital eye (Section V): pure computation, no HTTP, no files but model I/O."""
