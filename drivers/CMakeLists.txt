# Hardware edges (cameras, Modbus server); each behind a small interface with a fake.
