# motions: see DESIGN.md
