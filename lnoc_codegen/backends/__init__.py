"""Code-generation backends, one folder each (printer, config, templates)."""
