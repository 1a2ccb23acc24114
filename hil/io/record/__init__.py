"""The run record: its schema (columns with units, summary keys), the writer and the report."""
