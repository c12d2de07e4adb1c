"""Robot links: the FANUC-style UDP protocol and its codec (the runtime issue fills this in)."""
