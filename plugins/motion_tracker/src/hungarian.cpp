#include "hungarian.hpp"

#include <algorithm>
#include <cstddef>
#include <limits>

namespace safeland::motion {

namespace {

// Classic potentials formulation for n <= m (rows <= cols), 1-based internally.
std::vector<int> solveRowsLeCols(const std::vector<double>& a, int n, int m, bool transposed) {
  const double kInf = std::numeric_limits<double>::infinity();
  auto cost = [&](int i, int j) { return transposed ? a[static_cast<std::size_t>(j) * n + i] : a[static_cast<std::size_t>(i) * m + j]; };
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0), minv(m + 1);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);
  std::vector<char> used(m + 1);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::fill(minv.begin(), minv.end(), kInf);
    std::fill(used.begin(), used.end(), 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = kInf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = cost(i0 - 1, j - 1) - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> row_to_col(n, -1);
  for (int j = 1; j <= m; ++j)
    if (p[j] != 0) row_to_col[p[j] - 1] = j - 1;
  return row_to_col;
}

}  // namespace

std::vector<int> solveAssignment(const std::vector<double>& cost, int rows, int cols) {
  if (rows <= 0 || cols <= 0) return std::vector<int>(rows > 0 ? rows : 0, -1);
  if (rows <= cols) return solveRowsLeCols(cost, rows, cols, false);
  // More rows than columns: solve the transposed problem and invert the mapping.
  const std::vector<int> col_to_row = solveRowsLeCols(cost, cols, rows, true);
  std::vector<int> row_to_col(rows, -1);
  for (int c = 0; c < cols; ++c)
    if (col_to_row[c] >= 0) row_to_col[col_to_row[c]] = c;
  return row_to_col;
}

}  // namespace safeland::motion
