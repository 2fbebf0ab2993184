"""The report's sections, one module each: a function from the `ReportContext` to a `Section`.

`build` runs them in the report's order; no section reads another's results.
"""
