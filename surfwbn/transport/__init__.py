"""The transport chain on a mesh or a point cloud: quadrature, measures, costs, plans, separation."""
