"""Reports: load a run's outputs, draw figures, tables, render pages, assemble the PDF and HTML."""
