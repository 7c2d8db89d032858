"""``benchkit sweep``: many forecasts of driveline variants, on any execution backend."""
