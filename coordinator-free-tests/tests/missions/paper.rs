//! The paper's two experiments with ST-GCS bids, as separate processes.

use super::common::*;

#[test]
fn paper_exp1_one_agent_three_rooftops() -> anyhow::Result<()> {
    let (m, r) = run_within("paper-exp1", &config("paper-exp1.toml"), &[], PAPER_LIMIT)?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    assert_eq!(r[0].path.len(), 3);
    assert!(r[0].counters.gcs_solves > 0, "ST-GCS bids expected");
    Ok(())
}

#[test]
fn paper_exp2_three_agents_six_tasks() -> anyhow::Result<()> {
    let (m, r) = run_within("paper-exp2", &config("paper-exp2.toml"), &[], PAPER_LIMIT)?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert!(
            a.counters.gcs_solves > 0,
            "agent {}: ST-GCS bids expected",
            a.id
        );
        assert!(
            a.counters.messages_received > 0,
            "agent {} heard nobody",
            a.id
        );
    }
    Ok(())
}
