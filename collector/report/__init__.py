"""Rendering what the checks found: the HTML report page, its figures, the dataset page."""
