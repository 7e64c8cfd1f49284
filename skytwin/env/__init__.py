"""skytwin.env."""
