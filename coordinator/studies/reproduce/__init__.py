"""The reproduction of the papers: one module per paper, claims, and the report."""
