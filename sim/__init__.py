"""The virtual lab: a true structure and a hammer hit behind the drivers' protocols."""
