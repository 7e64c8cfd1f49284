"""skytwin.twin."""
