"""The paper's eight vertical-bending controllers as plugins, and the 100 Hz controller node."""
