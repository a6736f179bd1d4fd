"""The mrr command-line tool, graph bring-up, and experiment recording."""
