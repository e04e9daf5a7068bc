//! Robot leases: which server of a fleet drives a robot. A lease is taken
//! when free or expired, renewed while its server lives, and taken over
//! once its server stopped renewing it; the trials that server left running
//! on the robot are then interrupted, their samples kept.

use std::time::Duration;

use crate::{Result, Storage, StorageError, timestamp_after};

/// What [`Storage::take_lease`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Lease {
    /// This holder has the lease (newly, or renewed).
    Held {
        /// It was free, expired or another holder's before: trials left
        /// running on the robot were marked interrupted (how many).
        taken_over: Option<u64>,
    },
    /// Another holder's, until its expiry.
    Elsewhere { holder: String, expires_at: String },
}

impl Storage {
    /// Takes or renews the lease of robot `robot_id` for `holder`, valid
    /// for `ttl`: when it is free, expired, or the holder's own (or with
    /// `force`, whoever held it: one station's file has one server). Taking
    /// it over from another holder (or from nobody) marks the trials
    /// running on the robot as interrupted, in the same transaction; a
    /// holder renewing its own lease, even late, interrupts nothing.
    ///
    /// # Errors
    /// A database error.
    pub async fn take_lease(
        &self,
        robot_id: i64,
        holder: &str,
        ttl: Duration,
        force: bool,
    ) -> Result<Lease> {
        let now = crate::now();
        let expires = timestamp_after(ttl);
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let before: Option<(String, String)> =
                sqlx::query_as("SELECT holder, expires_at FROM robot_leases WHERE robot_id = $1")
                    .bind(robot_id)
                    .fetch_optional(&mut *tx)
                    .await?;
            if let Some((h, until)) = &before
                && h != holder
                && *until >= now
                && !force
            {
                return Ok(Lease::Elsewhere {
                    holder: h.clone(),
                    expires_at: until.clone(),
                });
            }
            sqlx::query(
                "INSERT INTO robot_leases (robot_id, holder, acquired_at, expires_at)
                 VALUES ($1, $2, $3, $4)
                 ON CONFLICT (robot_id) DO UPDATE SET holder = excluded.holder,
                     acquired_at = CASE WHEN robot_leases.holder = excluded.holder
                                        THEN robot_leases.acquired_at ELSE excluded.acquired_at END,
                     expires_at = excluded.expires_at",
            )
            .bind(robot_id)
            .bind(holder)
            .bind(&now)
            .bind(&expires)
            .execute(&mut *tx)
            .await?;
            let renewed = before.as_ref().is_some_and(|(h, _)| h == holder);
            let taken_over = if renewed {
                None
            } else {
                // The trials' rows locked first (waiting for a batch being
                // written to them), so that the count below, a statement
                // of its own, sees every batch committed.
                sqlx::query(
                    "UPDATE trials SET status = status
                     WHERE status = 'running'
                       AND session_id IN (SELECT id FROM sessions WHERE robot_id = $1)",
                )
                .bind(robot_id)
                .execute(&mut *tx)
                .await?;
                let r = sqlx::query(
                    "UPDATE trials SET status = 'interrupted',
                         abort_reason = 'the server driving the robot stopped while the trial ran',
                         ended_at = $2,
                         samples = (SELECT CAST(COALESCE(SUM(count), 0) AS BIGINT) FROM sample_batches b
                                    WHERE b.trial_id = trials.id)
                     WHERE status = 'running'
                       AND session_id IN (SELECT id FROM sessions WHERE robot_id = $1)",
                )
                .bind(robot_id)
                .bind(&now)
                .execute(&mut *tx)
                .await?;
                // (A sweep is not the robot's: any server may run one, and
                // its own heartbeat says whether its server lives.)
                Some(r.rows_affected())
            };
            tx.commit().await?;
            Ok(Lease::Held { taken_over })
        })
    }

    /// Gives the lease back (a server stopping cleanly), if `holder` has it.
    ///
    /// # Errors
    /// A database error.
    pub async fn release_lease(&self, robot_id: i64, holder: &str) -> Result<()> {
        crate::on!(self, pool => sqlx::query("DELETE FROM robot_leases WHERE robot_id = $1 AND holder = $2")
            .bind(robot_id)
            .bind(holder)
            .execute(pool)
            .await
            .map(|_| ())?);
        Ok(())
    }

    /// Who holds robot `robot_id`'s lease now (not expired), if anyone.
    ///
    /// # Errors
    /// A database error.
    pub async fn lease_holder(&self, robot_id: i64) -> Result<Option<(String, String)>> {
        let row: Option<(String, String)> = crate::on!(self, pool => sqlx::query_as(
            "SELECT holder, expires_at FROM robot_leases WHERE robot_id = $1 AND expires_at >= $2",
        )
        .bind(robot_id)
        .bind(crate::now())
        .fetch_optional(pool)
        .await?);
        Ok(row)
    }

    /// This database's identity (made once, at random, on first use).
    ///
    /// # Errors
    /// A database error.
    pub async fn identity(&self) -> Result<String> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let row: Option<(String,)> = sqlx::query_as("SELECT id FROM database_identity")
                .fetch_optional(&mut *tx)
                .await?;
            let id = match row {
                Some((id,)) => id,
                None => {
                    let id = random_id();
                    sqlx::query("INSERT INTO database_identity (id) VALUES ($1)")
                        .bind(&id)
                        .execute(&mut *tx)
                        .await?;
                    id
                }
            };
            tx.commit().await?;
            Ok::<_, StorageError>(id)
        })
    }
}

/// 128 random bits as hex, from the OS (the std hasher's random keys, twice
/// over the time and the process: no extra crate for an identity).
fn random_id() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut out = String::new();
    for salt in 0..2u64 {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(salt);
        h.write_u128(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos()),
        );
        h.write_u32(std::process::id());
        out.push_str(&format!("{:016x}", h.finish()));
    }
    out
}
