//! Rewriting a rig file's gust calibration in place: the `[[gust_generator.calibration]]`
//! tables (and the comment that describes them) are replaced by new ones with their
//! provenance; every other line of the file, comments included, is kept as written.

/// One calibration table as the rig file writes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub airspeed_mps: f64,
    pub frequency_hz: Vec<f64>,
    pub a1_deg: Vec<f64>,
    pub a2_deg: Vec<f64>,
}

fn array(v: &[f64]) -> String {
    // Debug keeps a decimal point (TOML floats; "0" would be an integer).
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn is_header(l: &str) -> bool {
    l.trim_start().starts_with('[')
}

/// `text` with its calibration tables replaced by `tables` under `provenance` comments, and,
/// given `delay` (value, comment), `gust_generator.convection_delay_s` set to it.
pub fn rewrite_gust_calibration(
    text: &str,
    provenance: &[String],
    tables: &[Table],
    delay: Option<&(f64, String)>,
) -> Result<String, String> {
    let lines: Vec<&str> = text.lines().collect();
    let Some(section) = lines.iter().position(|l| l.trim() == "[gust_generator]") else {
        return Err("the rig file has no [gust_generator] table to calibrate".into());
    };
    let mut keep = vec![true; lines.len()];
    let mut insert_at = None;
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim() != "[[gust_generator.calibration]]" {
            i += 1;
            continue;
        }
        if insert_at.is_none() {
            // The comment right above the first table describes the old values.
            let mut c = i;
            while c > 0 && lines[c - 1].trim_start().starts_with('#') {
                c -= 1;
            }
            for k in keep.iter_mut().take(i).skip(c) {
                *k = false;
            }
            insert_at = Some(c);
        }
        keep[i] = false;
        i += 1;
        while i < lines.len()
            && !lines[i].trim().is_empty()
            && !is_header(lines[i])
            && !lines[i].trim_start().starts_with('#')
        {
            keep[i] = false;
            i += 1;
        }
        while i < lines.len() && lines[i].trim().is_empty() {
            keep[i] = false;
            i += 1;
        }
    }
    // Without tables yet: at the end of the [gust_generator] table.
    let insert_at = insert_at.unwrap_or_else(|| {
        let mut e = section + 1;
        while e < lines.len() && !is_header(lines[e]) {
            e += 1;
        }
        e
    });
    let mut block = String::new();
    for p in provenance {
        block.push_str(&format!("# {p}\n"));
    }
    for t in tables {
        block.push_str(&format!(
            "[[gust_generator.calibration]]\nairspeed_mps = {:?}\nfrequency_hz = {}\na1_deg = {}\na2_deg = {}\n\n",
            t.airspeed_mps,
            array(&t.frequency_hz),
            array(&t.a1_deg),
            array(&t.a2_deg)
        ));
    }
    let mut out = String::with_capacity(text.len() + block.len());
    let mut in_generator = false;
    for (k, l) in lines.iter().enumerate() {
        if k == insert_at {
            out.push_str(&block);
        }
        if is_header(l) {
            in_generator = l.trim() == "[gust_generator]";
        }
        if !keep[k] {
            continue;
        }
        if in_generator
            && let Some((v, comment)) = delay
            && l.trim_start().starts_with("convection_delay_s")
        {
            out.push_str(&format!(
                "# convection_delay_s {comment}\nconvection_delay_s = {v:?}\n"
            ));
            continue;
        }
        out.push_str(l);
        out.push('\n');
    }
    if insert_at >= lines.len() {
        out.push_str(&block);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const RIG: &str = "[rig]\nname = \"x\"\n\n[gust_generator]\n# why\nconvection_delay_s = 0.0\n\
        ratio = 2.0\n\n# old shape\n# more of it\n[[gust_generator.calibration]]\nairspeed_mps = 18.5\n\
        frequency_hz = [0.0, 12.5]\na1_deg = [0.0, 1.26]\na2_deg = [0.0, 0.2]\n\n\
        [[gust_generator.calibration]]\nairspeed_mps = 25.0\nfrequency_hz = [0.0, 12.5]\n\
        a1_deg = [0.0, 1.1]\na2_deg = [0.0, 0.17]\n\n[sensors]\n# kept\nx = 1\n";

    #[test]
    fn tables_are_replaced_and_everything_else_kept() {
        let t = Table {
            airspeed_mps: 18.5,
            frequency_hz: vec![0.0, 10.0, 20.0],
            a1_deg: vec![0.0, 1.2, 1.4],
            a2_deg: vec![0.0, 0.2, 0.25],
        };
        let out = rewrite_gust_calibration(
            RIG,
            &["made today".into()],
            &[t],
            Some(&(0.001, "fitted".into())),
        )
        .expect("rewritten");
        assert!(!out.contains("old shape") && !out.contains("1.26") && !out.contains("25.0"));
        assert_eq!(out.matches("[[gust_generator.calibration]]").count(), 1);
        assert!(
            out.contains("# made today\n[[gust_generator.calibration]]\nairspeed_mps = 18.5\n")
        );
        assert!(out.contains("frequency_hz = [0.0, 10.0, 20.0]"));
        assert!(out.contains("# convection_delay_s fitted\nconvection_delay_s = 0.001\n"));
        assert!(out.contains("# why\n") && out.contains("[sensors]\n# kept\nx = 1\n"));
        let parsed: toml::Value = toml::from_str(&out).expect("valid TOML");
        assert_eq!(
            parsed["gust_generator"]["calibration"][0]["a1_deg"][1].as_float(),
            Some(1.2)
        );
        assert!(rewrite_gust_calibration("[rig]\n", &[], &[], None).is_err());
    }
}
