//! The Foxglove layout a run of URDF arms writes beside its `run.mcap` (`foxglove-layout.json`):
//! a 3-D panel that draws both arms from their URDFs at the link frames of `/master/links` and
//! `/slave/links`, and plots of the tracking along each translation axis. The planar arm's
//! layout is `docs/foxglove-layout.json`, the same for every run; this one names the run's own
//! URDF files, so it is written per run.

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::{Value, json};

use crate::frames::{LINKS_TOPICS, WORLD};
use teleop_scenario::Scenario;

/// The file's name in a run folder.
pub const FILE: &str = "foxglove-layout.json";

/// A plot panel of `series` (`(message path, label)`).
fn plot(title: &str, series: &[(String, String)]) -> Value {
    let paths: Vec<Value> = series
        .iter()
        .map(|(value, label)| {
            json!({
                "value": value,
                "label": label,
                "enabled": true,
                "timestampMethod": "receiveTime"
            })
        })
        .collect();
    json!({
        "title": title,
        "foxglovePanelTitle": title,
        "paths": paths,
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "showLegend": true,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": false,
        "isSynced": true,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240
    })
}

/// A URDF layer of the 3-D panel: the arm in `urdf`, its frames behind `prefix`.
fn urdf_layer(label: &str, urdf: &Path, prefix: &str, order: u32) -> Value {
    json!({
        "visible": true,
        "layerId": "foxglove.Urdf",
        "label": label,
        "sourceType": "filePath",
        "filePath": urdf.display().to_string(),
        "url": format!("file://{}", urdf.display()),
        "framePrefix": prefix,
        "displayMode": "auto",
        "fallbackColor": "#a0a0a0",
        "order": order
    })
}

/// The layout of `scenario`'s run; `None` for the planar arm.
pub fn of(scenario: &Scenario) -> Option<Value> {
    let (master, slave) = (
        scenario.master.urdf.as_ref()?,
        scenario.slave.urdf.as_ref()?,
    );
    let axes = ["x", "y", "z"];
    let mut panels = serde_json::Map::new();
    panels.insert(
        "3D!arms".into(),
        json!({
            "followMode": "follow-pose",
            "followTf": WORLD,
            "cameraState": {
                "perspective": true,
                "distance": 3.0,
                "phi": 60.0,
                "thetaOffset": 45.0,
                "targetOffset": [0.0, 0.0, 0.4],
                "target": [0.0, 0.0, 0.0],
                "targetOrientation": [0.0, 0.0, 0.0, 1.0],
                "fovy": 45.0,
                "near": 0.01,
                "far": 100.0
            },
            "scene": { "transforms": { "showLabel": false, "axisScale": 0.5 } },
            "transforms": {},
            "topics": {
                LINKS_TOPICS[0]: { "visible": true },
                LINKS_TOPICS[1]: { "visible": true }
            },
            "layers": {
                "grid": {
                    "visible": true,
                    "layerId": "foxglove.Grid",
                    "frameId": WORLD,
                    "size": 4,
                    "divisions": 40,
                    "order": 1
                },
                "urdf-master": urdf_layer("master", master, "master/", 2),
                "urdf-slave": urdf_layer("slave", slave, "slave/", 3)
            }
        }),
    );
    for (i, axis) in axes.iter().enumerate() {
        panels.insert(
            format!("Plot!position-{axis}"),
            plot(
                &format!("Position tracking, {axis} (m)"),
                &[
                    (format!("/master/handle.x[{i}]"), "master x_m".into()),
                    (format!("/slave/tool.x[{i}]"), "slave x_s".into()),
                ],
            ),
        );
        panels.insert(
            format!("Plot!force-{axis}"),
            plot(
                &format!("Force tracking, {axis} (N)"),
                &[
                    (format!("/operator/force.f[{i}]"), "operator f_h".into()),
                    (
                        format!("/environment/force.f[{i}]"),
                        "environment f_e".into(),
                    ),
                ],
            ),
        );
    }
    let joints = |side: &str, field: &str, n: usize| -> Vec<(String, String)> {
        (0..n)
            .map(|j| {
                (
                    format!("/{side}/telemetry.{field}[{j}]"),
                    format!("{field} {}", j + 1),
                )
            })
            .collect()
    };
    let n = scenario.slave.chain.as_ref().map_or(0, |c| c.dof());
    panels.insert(
        "Plot!masses-slave".into(),
        plot("Slave mass estimates (kg)", &joints("slave", "masses", n)),
    );
    panels.insert(
        "Plot!joints-slave".into(),
        plot("Slave joints (rad)", &joints("slave", "q", n)),
    );
    let column = |a: &str, b: &str, c: &str| {
        json!({
            "direction": "column",
            "first": a,
            "second": { "direction": "column", "first": b, "second": c },
            "splitPercentage": 33
        })
    };
    Some(json!({
        "configById": panels,
        "globalVariables": {},
        "userNodes": {},
        "linkedGlobalVariables": [],
        "playbackConfig": { "speed": 1, "messageOrder": "receiveTime" },
        "layout": {
            "direction": "row",
            "first": "3D!arms",
            "second": {
                "direction": "row",
                "first": column("Plot!position-x", "Plot!position-y", "Plot!position-z"),
                "second": {
                    "direction": "row",
                    "first": column("Plot!force-x", "Plot!force-y", "Plot!force-z"),
                    "second": {
                        "direction": "column",
                        "first": "Plot!masses-slave",
                        "second": "Plot!joints-slave"
                    }
                }
            },
            "splitPercentage": 40
        }
    }))
}

/// Writes `dir/foxglove-layout.json` for `scenario`'s run of URDF arms; nothing for the
/// planar arm.
pub fn write(dir: &Path, scenario: &Scenario) -> Result<()> {
    let Some(layout) = of(scenario) else {
        return Ok(());
    };
    let path = dir.join(FILE);
    let text = serde_json::to_string_pretty(&layout).expect("a JSON value serialises");
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The panels the layout tree names, depth first.
    fn placed(node: &Value, out: &mut Vec<String>) {
        match node {
            Value::String(id) => out.push(id.clone()),
            Value::Object(split) => {
                placed(&split["first"], out);
                placed(&split["second"], out);
            }
            _ => panic!("{node}"),
        }
    }

    #[test]
    fn every_panel_is_placed_once_and_the_planar_arm_has_no_layout() {
        assert!(of(&Scenario::paper()).is_none());
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let scenario = Scenario::load(&dir.join("panda-wall.toml"), &[]).unwrap();
        let layout = of(&scenario).unwrap();
        let mut ids = Vec::new();
        placed(&layout["layout"], &mut ids);
        let mut configured: Vec<String> = layout["configById"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        ids.sort();
        configured.sort();
        assert_eq!(ids, configured);
        let urdf = &layout["configById"]["3D!arms"]["layers"]["urdf-slave"]["filePath"];
        assert!(
            urdf.as_str().is_some_and(
                |p| p.ends_with("assets/robots/panda.urdf") && Path::new(p).is_absolute()
            ),
            "{urdf}"
        );
    }
}
