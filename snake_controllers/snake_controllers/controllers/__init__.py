"""The paper's eight controllers (Section 2.2), one short module each, registered as entry points."""
