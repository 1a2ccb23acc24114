"""CAN: the bus factory, the DBC codec with E2E, receiver supervision, a node's port and the signal map."""
