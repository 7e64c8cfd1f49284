"""skytwin.world."""
