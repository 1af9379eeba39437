"""Reading the skinned character (§3.1, :func:`sdfjoint.io.load.load_skinned`) and writing output files."""
