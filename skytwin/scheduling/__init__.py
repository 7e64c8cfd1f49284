"""skytwin.scheduling."""
