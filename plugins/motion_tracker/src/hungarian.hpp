#pragma once
/// Minimum-cost assignment (Hungarian / Kuhn-Munkres with potentials, O(n^2 m)).
#include <vector>

namespace safeland::motion {

/// Solves the rectangular assignment problem for a row-major `rows` x `cols` cost matrix.
/// Returns, for each row, the assigned column or -1. Every row is assigned when rows <= cols (and
/// every column when cols < rows); callers mark forbidden pairs with a large finite cost and drop
/// those pairs afterwards. Costs must be finite.
std::vector<int> solveAssignment(const std::vector<double>& cost, int rows, int cols);

}  // namespace safeland::motion
