//! Plain directed-graph helpers shared by the planner's pruning and the
//! solver's own clean-up.

/// Marks every vertex reachable from `starts` along `adj`, visiting only
/// vertices for which `allowed` holds (starts included).
pub(crate) fn reachable(
    adj: &[Vec<usize>],
    starts: impl IntoIterator<Item = usize>,
    allowed: impl Fn(usize) -> bool,
) -> Vec<bool> {
    let mut seen = vec![false; adj.len()];
    let mut stack: Vec<usize> = Vec::new();
    for s in starts {
        if allowed(s) && !seen[s] {
            seen[s] = true;
            stack.push(s);
        }
    }
    while let Some(u) = stack.pop() {
        for &v in &adj[u] {
            if !seen[v] && allowed(v) {
                seen[v] = true;
                stack.push(v);
            }
        }
    }
    seen
}

#[cfg(test)]
mod tests {
    #[test]
    fn reachability_respects_direction_and_filter() {
        // 0 -> 1 -> 2, 3 -> 2
        let adj = vec![vec![1], vec![2], vec![], vec![2]];
        assert_eq!(
            super::reachable(&adj, [0], |_| true),
            [true, true, true, false]
        );
        assert_eq!(
            super::reachable(&adj, [0], |v| v != 1),
            [true, false, false, false]
        );
    }
}
