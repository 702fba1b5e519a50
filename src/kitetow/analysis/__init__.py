"""Analysis and figures: read results (datasets, run directories), never kernel internals."""
