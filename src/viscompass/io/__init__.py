"""Input and output at the edges: images, datasets, CSV files, atomic writes."""
