"""The report: claims judged against the metrics, the findings, the rendered documents and the headline."""
