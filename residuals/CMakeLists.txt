# residuals: see DESIGN.md
