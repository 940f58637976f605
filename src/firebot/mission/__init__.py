"""The mission: walk into the building, look, report how many survivors and where."""
