//! JSON values as TOML values (a GeoJSON file's `mission` member carries TOML mission keys),
//! and the deep merge of one TOML table over another.

/// `v` as a TOML value; `path` names it in the error (JSON `null` has no TOML form).
pub fn to_toml(v: &serde_json::Value, path: &str) -> Result<toml::Value, String> {
    Ok(match v {
        serde_json::Value::Null => {
            return Err(format!(
                "`{path}`: null is not a mission value; leave the key out"
            ));
        }
        serde_json::Value::Bool(b) => toml::Value::Boolean(*b),
        serde_json::Value::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(
                n.as_f64()
                    .ok_or_else(|| format!("`{path}`: {n} is out of range"))?,
            ),
        },
        serde_json::Value::String(s) => toml::Value::String(s.clone()),
        serde_json::Value::Array(a) => toml::Value::Array(
            a.iter()
                .enumerate()
                .map(|(i, x)| to_toml(x, &format!("{path}[{i}]")))
                .collect::<Result<_, _>>()?,
        ),
        serde_json::Value::Object(o) => toml::Value::Table(
            o.iter()
                .map(|(k, x)| {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    Ok((k.clone(), to_toml(x, &p)?))
                })
                .collect::<Result<_, String>>()?,
        ),
    })
}

/// `over` merged into `base`: tables key by key, anything else replaced.
pub fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_numbers_keep_their_kind_and_tables_merge_deeply() {
        let j =
            serde_json::json!({"budget": {"t_available_s": 9000, "reserve_s": 1.5}, "name": "x"});
        let t = to_toml(&j, "").unwrap();
        let t = t.as_table().unwrap().clone();
        assert_eq!(t["budget"]["t_available_s"], toml::Value::Integer(9000));
        assert_eq!(t["budget"]["reserve_s"], toml::Value::Float(1.5));
        let mut base: toml::Table = toml::from_str(
            "name = \"a\"\n[budget]\nt_available_s = 1.0\nreserve_s = 0.0\nother = 3\n",
        )
        .unwrap();
        merge(&mut base, t);
        assert_eq!(base["name"].as_str(), Some("x"));
        assert_eq!(base["budget"]["other"].as_integer(), Some(3));
        assert_eq!(base["budget"]["t_available_s"].as_integer(), Some(9000));
        let e = to_toml(&serde_json::json!({"a": {"b": null}}), "mission").unwrap_err();
        assert!(e.contains("mission.a.b"), "{e}");
    }
}
