"""The build report: its document model, sections, headline, results.json and traces."""
