"""Pictures of a plan: a static figure and an interactive page."""
