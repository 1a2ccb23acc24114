"""The live view the daemon's control API serves (hil/control/server.py): static/ holds its page, script and
style, shipped as package data; nothing is fetched from elsewhere (no CDN: a rig may have no network)."""
