"""Object sets and the mesh -> simulation-ready object pipeline."""
