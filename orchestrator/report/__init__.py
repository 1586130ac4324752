"""What a run's log says: metrics, the paper's claims judged, figures, the report and the CSV
export, the ablation table."""
