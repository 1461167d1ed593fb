"""Show the results of a run: figures, VTK frames, renders, the summary table
(docs/architecture.md)."""
