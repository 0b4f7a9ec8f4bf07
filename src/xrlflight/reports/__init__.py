"""Explanation reports and figures of flights; the aircraft model checks."""
