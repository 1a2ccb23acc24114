"""Files users write: configuration, driving schedules and pedal traces, read and checked."""
