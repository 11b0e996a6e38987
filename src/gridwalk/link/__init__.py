"""The serial link to a running robot: frames and payloads (proto), the host client (client), a seeded
fault-injecting proxy (proxy) and the virtual robot in simavr (virtual). pyserial is imported only where a real
port is opened."""
