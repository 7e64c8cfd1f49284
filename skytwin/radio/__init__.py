"""skytwin.radio."""
