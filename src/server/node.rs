//! The replica's node id: the first part of every job id it gives (`{node}.{16 hex}`),
//! so that a proxy in front of several replicas routes a job's requests to the replica
//! that runs it from the path alone, with no state shared between replicas
//! (`deploy/`, docs/operations.md "Several replicas").
//!
//! A node id is a DNS label (RFC 1123): 1 to 63 lowercase letters, digits and `-`,
//! neither first nor last a `-`; a Kubernetes pod name of a StatefulSet is one. It holds
//! no `.`, so the id's last `.` ends it.

use std::fmt;

/// The longest node id: a DNS label.
pub const MAX_NODE_ID: usize = 63;

/// The id of the job `hash` on the node `node`: `{node}.{hash as 16 hex digits}`.
pub fn job_id(node: &NodeId, hash: u64) -> String {
    format!("{node}.{hash:016x}")
}

/// A validated node id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeId(String);

impl NodeId {
    /// `text` if it is a node id; else why not, in the words of the flag.
    pub fn parse(text: &str) -> Result<NodeId, String> {
        let problem = if text.is_empty() {
            Some("is empty".to_owned())
        } else if text.len() > MAX_NODE_ID {
            Some(format!(
                "is {} characters long; at most {MAX_NODE_ID}",
                text.len()
            ))
        } else if let Some(bad) = text
            .chars()
            .find(|c| !(c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '-'))
        {
            Some(format!(
                "holds `{}`; only lowercase letters, digits and `-` may appear",
                bad.escape_default()
            ))
        } else if text.starts_with('-') || text.ends_with('-') {
            Some("starts or ends with `-`".to_owned())
        } else {
            None
        };
        match problem {
            None => Ok(NodeId(text.to_owned())),
            Some(problem) => Err(format!(
                "`{}` is not a node id: it {problem} (a DNS label such as `grasp-force-0`)",
                text.chars().take(80).collect::<String>().escape_default()
            )),
        }
    }

    /// A node id made from a host name: its first label, lowercased, every other
    /// character turned into `-`, cut to [`MAX_NODE_ID`]; `node` when nothing is left.
    pub fn from_hostname(hostname: &str) -> NodeId {
        let label = hostname.trim().split('.').next().unwrap_or_default();
        let mapped: String = label
            .chars()
            .map(|c| {
                let c = c.to_ascii_lowercase();
                if c.is_ascii_lowercase() || c.is_ascii_digit() {
                    c
                } else {
                    '-'
                }
            })
            .take(MAX_NODE_ID)
            .collect();
        let trimmed = mapped.trim_matches('-');
        NodeId(if trimmed.is_empty() {
            "node".to_owned()
        } else {
            trimmed.to_owned()
        })
    }

    /// The default: from this machine's host name (a pod's name in Kubernetes).
    pub fn from_this_host() -> NodeId {
        NodeId::from_hostname(&hostname().unwrap_or_default())
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The host name: the kernel's (Linux), else `$HOSTNAME`.
fn hostname() -> Option<String> {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .filter(|name| !name.trim().is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_node_ids_and_other_text_is_refused_with_its_reason() {
        for good in ["a", "grasp-force-0", "node-7", "0", &"x".repeat(63)] {
            assert_eq!(NodeId::parse(good).unwrap().as_str(), good);
        }
        for (bad, why) in [
            ("", "is empty"),
            ("Grasp", "holds `G`"),
            ("a.b", "holds `.`"),
            ("a b", "holds ` `"),
            ("-a", "starts or ends"),
            ("a-", "starts or ends"),
            (&"x".repeat(64), "64 characters"),
        ] {
            let error = NodeId::parse(bad).unwrap_err();
            assert!(error.contains(why), "{bad:?}: {error}");
        }
    }

    #[test]
    fn host_names_become_node_ids() {
        for (host, node) in [
            ("grasp-force-0\n", "grasp-force-0"),
            ("Build_Box.example.org", "build-box"),
            ("--", "node"),
            ("", "node"),
        ] {
            let id = NodeId::from_hostname(host);
            assert_eq!(id.as_str(), node);
            assert_eq!(NodeId::parse(id.as_str()), Ok(id));
        }
        let long = NodeId::from_hostname(&"h".repeat(100));
        assert_eq!(long.as_str().len(), MAX_NODE_ID);
        assert!(NodeId::parse(NodeId::from_this_host().as_str()).is_ok());
    }

    #[test]
    fn a_job_id_is_the_node_a_dot_and_sixteen_hex_digits() {
        let node = NodeId::parse("b").unwrap();
        assert_eq!(job_id(&node, 0xab), "b.00000000000000ab");
        assert_eq!(job_id(&node, u64::MAX), "b.ffffffffffffffff");
    }
}
