"""Debug images, benchmarks and (later) evaluation reports."""
