"""Region motion graphs: similarity, build, file format, synthesis, smoothing, idle."""
