"""utpp."""
